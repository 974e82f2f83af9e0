"""Localization: Monte Carlo localization, localization health, gate tracks.

A leaf package: it imports nothing from mission/, behaviours/ or trees/.
"""
