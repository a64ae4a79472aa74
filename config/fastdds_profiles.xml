<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profiles parabot's nodes load when the environment names no profiles file of its own
  (FASTRTPS_DEFAULT_PROFILES_FILE; see README, "DDS settings"). Only one setting:

  A service server (and an action server: its goal, cancel and result services) sends a
  response only once its response writer has matched the client's response reader, and waits
  for that match at most the writer's reliability max_blocking_time (rmw_fastrtps
  rmw_response.cpp; the "service" profile is the one rmw_fastrtps reads for every service's
  response writer, ros2/rmw_fastrtps#704). Fast DDS's default is 100 ms: on a loaded machine
  a client that calls as soon as it sees the server can be matched later than that, and the
  server drops the response ("failed to send response (timeout): client will not receive
  response"); the client then waits for nothing. Seen once in a full test run here (ComputeFK
  to ik_node). 2 s covers discovery under the loads measured here while staying below the
  clients' call timeouts (5 s and more); a client that has gone is detected at once and does
  not wait.

  Your own profiles file replaces this one: copy the <publisher profile_name="service"> block
  into it.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <publisher profile_name="service">
      <qos>
        <reliability>
          <max_blocking_time>
            <sec>2</sec>
            <nanosec>0</nanosec>
          </max_blocking_time>
        </reliability>
      </qos>
    </publisher>
  </profiles>
</dds>
