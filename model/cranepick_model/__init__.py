"""cranepick_model: joint grasp detection and depth-aware instance segmentation (paper §4), its
training, evaluation and ONNX export for the C++ runtime. Commands run from model/ as
``/usr/bin/python3 -m cranepick_model.<train|evaluate|export|infer>``."""
