"""Command-line tools for running patients and recordings (``af-hemo set``, ``echo``, ``play``,
``bag`` ...): thin argparse front ends over ``af_hemo_ros.ros.client``, ``ros.player`` and
``recording``. Each module is one ``af-hemo`` subcommand (``add_arguments`` / ``run``)."""
