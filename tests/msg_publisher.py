"""A separate process for the message round-trip test: publishes `sample(T)` of every c4il_msgs
message on /c4il_msgs_test/<Type> (reliable, transient local) and serves Reset on
/c4il_msgs_test/reset, answering `sample(Reset.Response, request.seed)`."""

from __future__ import annotations

import c4il_msgs.msg
import rclpy
from c4il_msgs.srv import Reset
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# Run as a script, this file's folder is first on sys.path: msg_samples imports as in the tests.
from msg_samples import sample

MESSAGE_TYPES = ["StepResult", "Action", "CorrespondenceReward", "NodePair", "Correspondence"]
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("c4il_msgs_publisher")
    publishers = []
    for name in MESSAGE_TYPES:
        msg_type = getattr(c4il_msgs.msg, name)
        pub = node.create_publisher(msg_type, f"/c4il_msgs_test/{name}", LATCHED)
        pub.publish(sample(msg_type))
        publishers.append(pub)

    def answer(request: Reset.Request, response: Reset.Response) -> Reset.Response:
        filled = sample(Reset.Response, int(request.seed))
        for field in response.get_fields_and_field_types():
            setattr(response, field, getattr(filled, field))
        return response

    node.create_service(Reset, "/c4il_msgs_test/reset", answer)
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
