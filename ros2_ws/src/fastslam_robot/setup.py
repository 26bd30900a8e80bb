from glob import glob

from setuptools import find_packages, setup

package_name = 'fastslam_robot'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FastSLAM maintainers',
    maintainer_email='maintainers@fastslam.example.org',
    description='One FastSLAM 1.0 node per robot, sharing landmark estimates with the broker.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fastslam_node = fastslam_robot.robot_node:main',
        ],
    },
)
