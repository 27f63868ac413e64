from glob import glob

from setuptools import find_packages, setup

package_name = 'kdf_analysis'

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
    # The Foxglove layout of the live view (kdf run --foxglove, kdf node foxglove).
    package_data={package_name: ['data/foxglove_layout.json']},
    install_requires=['setuptools'],
    # colcon test runs pytest here, on kdf's suite (setup.cfg).
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='kdf developers',
    maintainer_email='kdf@example.com',
    description='kdf order tracking (live node and offline on bags), bags, plots and the kdf '
                'command line.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'analysis_node = kdf_analysis.nodes.analysis_node:main',
        'replay_node = kdf_analysis.nodes.replay_node:main',
        'foxglove_node = kdf_analysis.nodes.foxglove_node:main',
        'kdf = kdf_analysis.app.main:main',
    ]},
)
