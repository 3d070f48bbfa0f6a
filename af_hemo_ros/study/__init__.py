"""The paper's computational study (Anselmino et al. 2017): protocol, statistics, VCI, tables, plots.

Subcommands: ``af-hemo simulate`` (one configuration), ``af-hemo study`` (the 12-run protocol)
and ``af-hemo sensitivity`` (the +/-5 % parameter check). Everything here is ROS-free.
"""
