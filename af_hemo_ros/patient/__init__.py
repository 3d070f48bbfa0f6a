"""The ROS-free virtual patient: RR rhythm, setpoints, steady-clock pacing and the sample stream.

- ``rhythm``     RR-interval generators (sinus, paced, AF EMG with pink noise)
- ``setpoints``  MET / heart-rate targets with linear ramps and the command timeout
- ``pacing``     the steady-clock pacing of simulated time against wall time
- ``stream``     ``PatientStream``: the model advanced beat by beat, samples and beats out

Layer: imports ``model`` only; never rclpy. The ROS node (``af_hemo_ros.ros``) drives it.
"""
