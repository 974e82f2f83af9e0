"""Training of the ``learned`` cone detector (torch), above the simulator it draws frames with.

- :mod:`.synth`: labelled synthetic frames from the project's renderer (mission/sim/render.py)
  with domain randomisation; numpy/OpenCV only.
- :mod:`.data`: the real YOLO-labelled photos, augmentation and CenterNet targets.
- :mod:`.model`: the network (torch); :mod:`.train`: the training run and the ONNX export;
  :mod:`.torch_detector`: the same model run by torch (the ``torch`` detector backend).

Only :mod:`.model`, :mod:`.train` and :mod:`.torch_detector` import torch (an optional extra:
``pip install ".[train]"``). The robot runs the exported ONNX with OpenCV
(``perception.detectors.learned``).
"""
