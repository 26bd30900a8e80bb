from glob import glob

from setuptools import find_packages, setup

package_name = 'landmark_broker'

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
    description='Fuses the landmark estimates of several FastSLAM robots.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'landmark_broker = landmark_broker.broker_node:main',
        ],
    },
)
