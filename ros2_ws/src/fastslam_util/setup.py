from setuptools import find_packages, setup

package_name = 'fastslam_util'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/fastdds_profiles.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FastSLAM maintainers',
    maintainer_email='maintainers@fastslam.example.org',
    description='Plumbing shared by the FastSLAM node packages: node main() and shutdown, '
                'QoS, parameter descriptors, stamp conversions, error bases, the shared rules '
                '(angle wrapping, covariance validity) and the input feeder base node of the '
                'simulator and the bag player.',
    license='Apache-2.0',
)
