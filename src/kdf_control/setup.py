from glob import glob

from setuptools import find_packages, setup

package_name = 'kdf_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The nodes' parameter files, with their defaults (tools/node_config.py).
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='kdf developers',
    maintainer_email='kdf@example.com',
    description='kdf synthesis, lookup tables and the controller node that schedules '
                'eccentricity and phase.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'control_node = kdf_control.nodes.control_node:main',
    ]},
)
