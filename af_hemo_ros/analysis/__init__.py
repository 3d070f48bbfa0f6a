"""The paper's computational study (Anselmino et al. 2017) and the offline analysis of recordings:
protocol, statistics, VCI, tables, plots, ``af-hemo analyze``.

Subcommands: ``af-hemo simulate`` (one configuration), ``af-hemo study`` (the 12-run protocol),
``af-hemo sensitivity`` (the +/-5 % parameter check) and ``af-hemo analyze`` (recorded sessions,
read through ``af_hemo_ros.recording.reader``). Everything here is ROS-free.
"""
