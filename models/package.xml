<?xml version="1.0"?>
<package format="2">
  <name>spacebot</name>
  <version>0.1.0</version>
  <description>
    Models of space manipulators for spacebot: the SDFormat robot of
    Dubowsky, Vance and Torres (free-floating spacecraft + 3-DOF arm, Table I),
    its reaction-jet system file and reference tasks.
  </description>
  <maintainer email="spacebot@example.invalid">spacebot developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
