"""Localization: Monte Carlo localization, localization health, gate tracks.

A leaf package: it imports only planning/, never perception/, behaviours/, trees/ or mission/.
"""
