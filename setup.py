"""ament_python / setuptools package definition for evarobot_lowlevel."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'evarobot_lowlevel'
NODES = ['plant_node', 'controller_node', 'estimator_node', 'trajectory_node', 'recorder_node']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/rviz', glob('rviz/*.rviz')),
        (f'share/{PACKAGE}/foxglove', glob('foxglove/*.json')),
    ],
    python_requires='>=3.10',
    # rclpy and the message packages come from ROS 2 (colcon/apt) or requirements-ros.txt.
    # numba is optional at run time: without it the same kernels run as plain Python.
    install_requires=['numpy', 'PyYAML', 'ruamel.yaml', 'rosbags>=0.10', 'matplotlib', 'numba'],
    # `evarobot study` (docs/studies.md): Dask tasks and Parquet results; nothing else imports them.
    extras_require={'study': ['dask', 'distributed', 'pyarrow']},
    zip_safe=True,
    maintainer='evarobot_lowlevel developers',
    maintainer_email='dev@evarobot-lowlevel.invalid',
    description='Low-level control and payload/inertia estimation for a differential-drive robot.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'evarobot = {PACKAGE}.cli:main',
            # nodes/entry.py: a Ctrl-C while a node is still importing ends it quietly
            *[f'{name} = {PACKAGE}.nodes.entry:{name}' for name in NODES],
        ],
    },
)
