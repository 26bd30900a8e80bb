from setuptools import find_packages, setup

package_name = 'fastslam_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FastSLAM maintainers',
    maintainer_email='maintainers@fastslam.example.org',
    description='Bag tooling of the multi-robot FastSLAM system: recorder, player, bag I/O, recovery.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_recorder = fastslam_bag.recorder_node:main',
            'bag_player = fastslam_bag.player_node:main',
            'recover_bag = fastslam_bag.recover_bag:main',
        ],
    },
)
