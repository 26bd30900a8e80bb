from glob import glob

from setuptools import find_packages, setup

package_name = 'fastslam_mrclam'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FastSLAM maintainers',
    maintainer_email='maintainers@fastslam.example.org',
    description="Import of the UTIAS MRCLAM dataset as a bag of the system's inputs.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'import_mrclam = fastslam_mrclam.import_mrclam:main',
        ],
    },
)
