import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'loco_vib'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'config', 'scenarios'), glob('config/scenarios/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*launch.[pxy][yma]*')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy>=1.26',
        'scipy>=1.11',
        'pyyaml>=6.0',
        'numba>=0.60',
        'mcap>=1.2',
        'rosbags>=0.10',
        'zstandard>=0.22',
        'matplotlib>=3.8',
        'dask[distributed]>=2024.1',   # `loco-vib dataset`: runs as Dask tasks, locally or on a cluster
        'threadpoolctl>=3.5',          # simulator nodes: BLAS on one thread (ros/node_main; 3.5: the wheels' scipy_openblas)
    ],
    extras_require={
        # ROS 2 Jazzy client wheels; on a full ROS install these come from the system instead.
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        'test': ['pytest>=7', 'hypothesis>=6', 'pyarrow>=14'],
        # Parquet manifests and window exports beside the CSV / .npz ones
        'parquet': ['pyarrow>=14'],
    },
    zip_safe=True,
    maintainer='loco_vib maintainers',
    maintainer_email='maintainers@loco-vib.invalid',
    description='Locomotive transmission vibration simulator, monitor and MCAP recorder for ROS 2',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'loco-vib = loco_vib.cli:main',
            'simulator = loco_vib.ros.simulator_node:main',
            'monitor = loco_vib.ros.monitor_node:main',
            'recorder = loco_vib.ros.recorder_node:main',
            'replay = loco_vib.ros.replay_node:main',
        ],
    },
)
