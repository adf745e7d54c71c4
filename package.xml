<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_nn_control</name>
  <version>0.1.0</version>
  <description>
    Neural-net adaptive control of autonomous underwater vehicles (Li, Lee and Lee, ICRA 2002):
    a 6-DOF AUV plant simulator, the LPNN adaptive controller, trajectory generation,
    MCAP bag recording and replay, and offline analysis tools.
  </description>
  <maintainer email="maintainers@auv-nn-control.invalid">The auv_nn_control Authors</maintainer>
  <license>Apache-2.0</license>
  <!-- Placeholder addresses (.invalid, RFC 2606) until the package has a public home. -->
  <url type="website">https://auv-nn-control.invalid/</url>
  <url type="repository">https://auv-nn-control.invalid/auv_nn_control.git</url>
  <url type="bugtracker">https://auv-nn-control.invalid/auv_nn_control/issues</url>
  <author email="maintainers@auv-nn-control.invalid">The auv_nn_control Authors</author>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- For the launch files in share/auv_nn_control/launch. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- The plant's model compiled (auv_sim/fast.py); built and tested with numba 0.68. -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Bag writing and reading.  rosdep keys of ros/rosdistro rosdep/python.yaml: both are
       pip installs there (no distribution package); mcap-ros2-support pulls in mcap, which
       has no key of its own. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- Monte Carlo on Dask: a pip install (dask[distributed]), as the two above. -->
  <exec_depend>python3-distributed-pip</exec_depend>

  <!-- What the tests run: pytest with timeouts and hypothesis; test_flake8.py runs flake8 with
       the plugins ament_flake8 uses, test_pep257.py runs pydocstyle, test_copyright.py checks
       the headers itself (no ament_* lint package is imported). -->
  <test_depend>lifecycle_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-blind-except</test_depend>
  <test_depend>python3-flake8-builtins</test_depend>
  <test_depend>python3-flake8-class-newline</test_depend>
  <test_depend>python3-flake8-comprehensions</test_depend>
  <test_depend>python3-flake8-deprecated</test_depend>
  <test_depend>python3-flake8-import-order</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>pydocstyle</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
