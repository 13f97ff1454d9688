"""The arm over the network: ``armik serve`` (Zenoh), its clients, and ROS 2 interop.

Beside the viewer: it uses armik.hardware (the stream, the safety gate) and armik.control
(the link protocols), never the viewer; the command line composes them. Nothing from the wire
is trusted: every payload is decoded with size caps and finite checks, and every goal passes
the serving side's safety gate. The core never imports zenoh.
"""
