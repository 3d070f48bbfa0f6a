"""ament_python package af_hemo_ros (also pip-installable into a plain venv)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'af_hemo_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'af_hemo_ros': ['model/data/*.yaml', 'analysis/cohort/data/*.yaml', 'ros/monitor/static/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='af_hemo_ros developers',
    maintainer_email='af-hemo-ros@example.com',
    description='Virtual atrial-fibrillation patient (Korakianitis-Shi model) for ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'af-hemo = af_hemo_ros.cli:main',
            'virtual_patient = af_hemo_ros.ros.node:main',
            'recorder = af_hemo_ros.ros.recorder_node:main',
            'fixed_rate_controller = af_hemo_ros.controllers.fixed_rate:main',
            'shr_rule_controller = af_hemo_ros.controllers.shr_rule:main',
            'pvn_pi_controller = af_hemo_ros.controllers.pvn_pi:main',
        ],
    },
)
