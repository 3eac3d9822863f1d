<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_msgs</name>
  <version>0.1.0</version>
  <description>
    The five cooperation messages of coop (CAM, DENM, CPM, MCM, ACK_MCM) as ROS 2 message
    types: the paper's Figs. 1.4, 1.6, 1.8, 1.17 and 1.19, extended by the fields coop's
    protocol adds. coop's CDR codec writes exactly these layouts.
  </description>
  <maintainer email="coop@example.invalid">coop developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
