from glob import glob

from setuptools import find_packages, setup

package_name = 'kdf_sim'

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
    # The openTorsion engine data (MIT licence text and attribution beside it) and the
    # built-in project files.
    package_data={package_name: ['data/opentorsion_ice/*', 'data/projects/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='kdf developers',
    maintainer_email='kdf@example.com',
    description='kdf models (engine, mechanism, drivetrain, rig) and the simulation node, '
                'the time authority of the graph.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'sim_node = kdf_sim.nodes.sim_node:main',
    ]},
)
