# Copyright 2026 silpose_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

from glob import glob

from setuptools import find_packages, setup


package_name = 'silpose_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
    ],
    # ROS packages (rclpy, message packages) are deliberately not listed here: inside a ROS install
    # colcon takes them from package.xml, and on a pip-only machine .ci/requirements.txt brings the
    # PyPI wheels of ROS 2 Jazzy.
    install_requires=['numpy', 'opencv-python-headless', 'moderngl', 'numba', 'pyyaml', 'rosbags'],
    extras_require={'c3d': ['c3d']},  # C3D export only
    zip_safe=True,
    maintainer='silpose_ros developers',
    maintainer_email='silpose@example.com',
    description='Markerless human motion capture from multi-camera silhouettes by simulated '
    'annealing.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'silpose = silpose_ros.cli:main',
            'camera_sync = silpose_ros.ros.camera_sync_node:main',
            'estimator = silpose_ros.ros.estimator_node:main',
            'process_bag = silpose_ros.offline.process_bag:main',
        ],
    },
)
