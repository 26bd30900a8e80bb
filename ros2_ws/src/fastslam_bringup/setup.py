from glob import glob

from setuptools import find_packages, setup

package_name = 'fastslam_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/viz', glob('viz/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FastSLAM maintainers',
    maintainer_email='maintainers@fastslam.example.org',
    description='Bring-up of the multi-robot FastSLAM system: runs, sweeps, evaluation, figures, launch files.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run_scenario = fastslam_bringup.run_scenario:main',
            'run_experiment = fastslam_bringup.run_experiment:main',
            'evaluate_run = fastslam_bringup.evaluate_run:main',
            'experiment_report = fastslam_bringup.experiment_report:main',
            'offline_run = fastslam_bringup.offline:main',
            'foxglove_live = fastslam_bringup.foxglove_live:main',
        ],
    },
)
