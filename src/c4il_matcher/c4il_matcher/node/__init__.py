"""matcher_node, thin over the stream: the node (``matcher_node``), its parameters (``config``), QoS
(``qos``), its two robots (``robot_sources``), ``/diagnostics`` (``diagnostics``) and markers
(``markers``, laid out by ``correspondence_markers``).

May import: errors, body, matching, reward, stream; c4il_sim, c4il_msgs.
"""
