<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>my_controller</name>
  <version>0.1.0</version>
  <description>A minimal custom CNS controller for muscle_ros: copy, rename, change the law.</description>
  <maintainer email="you@example.invalid">you</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>muscle_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
