# Copyright 2026 The auv_nn_control Authors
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

"""
Build script of the auv_nn_control ament_python package.

The ROS 2 client libraries and message packages are not listed in ``install_requires``: on a
Jazzy install they come from the system (declared in package.xml), and without one from the
``ros-jazzy-*`` wheels in requirements-ros.txt.
"""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup
from setuptools.command.install_scripts import install_scripts

package_name = 'auv_nn_control'
# Executables a user calls by name, copied from lib/<package> (where setup.cfg puts every
# script, for ros2 run) to bin/ (on PATH after sourcing a colcon install).
ON_PATH = ('auv-nn',)


def config_files(sub: str) -> list:
    """
    List the files of one config sub-directory, so new files are installed without edits.

    Parameters
    ----------
    sub : str
        Name of the directory under ``config/`` (``vehicles``, ``scenarios``, ``params`` or
        ``montecarlo``).

    Returns
    -------
    list of str
        Sorted relative paths of the regular files in ``config/<sub>``.

    """
    return sorted(path for path in glob(os.path.join('config', sub, '*')) if os.path.isfile(path))


class InstallScriptsOnPath(install_scripts):
    """
    ``install_scripts`` that also puts the `ON_PATH` scripts into ``<prefix>/bin``.

    colcon (``setup.py install --install-scripts lib/auv_nn_control``) installs the console
    scripts where ``ros2 run`` looks for them; the CLI must also be on PATH, which sourcing the
    install's setup script extends with ``<prefix>/bin``.  A wheel build (pip) writes no
    scripts here (pip makes them itself, in ``bin/``), so nothing is copied then.
    """

    def run(self):
        """Install the scripts, then copy the ones in ON_PATH to ``<prefix>/bin``."""
        super().run()
        prefix = self.get_finalized_command('install').install_data
        bin_dir = os.path.join(prefix, 'bin')
        for path in list(self.get_outputs()):
            name = os.path.basename(path)
            if name not in ON_PATH or os.path.dirname(os.path.abspath(path)) == bin_dir:
                continue
            self.mkpath(bin_dir)
            target = os.path.join(bin_dir, name)
            self.copy_file(path, target)
            self.outfiles.append(target)


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'CHANGELOG.rst']),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
        ('share/' + package_name + '/config/foxglove', sorted(glob('config/foxglove/*.json'))),
    ] + [
        (os.path.join('share', package_name, 'config', sub), config_files(sub))
        for sub in ('vehicles', 'scenarios', 'params', 'montecarlo')
    ],
    install_requires=[
        'numpy',
        'numba',
        'pyyaml',
        'matplotlib',
        'mcap',
        'mcap-ros2-support',
        'rosbags',
        'dask[distributed]',
    ],
    zip_safe=True,
    author='The auv_nn_control Authors',
    author_email='maintainers@auv-nn-control.invalid',
    url='https://auv-nn-control.invalid/',      # placeholder, as in package.xml
    maintainer='The auv_nn_control Authors',
    maintainer_email='maintainers@auv-nn-control.invalid',
    description='Neural-net adaptive control of autonomous underwater vehicles (ICRA 2002).',
    license='Apache-2.0',
    python_requires='>=3.10',
    tests_require=['pytest'],
    cmdclass={'install_scripts': InstallScriptsOnPath},
    entry_points={
        'console_scripts': [
            'plant_node = auv_nn_control.ros.plant_node:main',
            'controller_node = auv_nn_control.ros.controller_node:main',
            'trajectory_node = auv_nn_control.ros.trajectory_node:main',
            'recorder_node = auv_nn_control.ros.recorder_node:main',
            'replay_node = auv_nn_control.ros.replay_node:main',
            'views_node = auv_nn_control.ros.views_node:main',
            'auv-nn = auv_nn_control.cli:main',
        ],
    },
)
