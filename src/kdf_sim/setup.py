from setuptools import setup

package_name = 'kdf_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='kdf developers',
    maintainer_email='kdf@example.com',
    description='kdf models (engine, mechanism, drivetrain, rig) and the simulation node, the time authority of the graph.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'sim_node = kdf_sim.sim_node:main',
    ]},
)
