"""af_hemo_ros: a virtual patient with atrial fibrillation for ROS 2 (Korakianitis-Shi model)."""

__version__ = '0.1.0'
