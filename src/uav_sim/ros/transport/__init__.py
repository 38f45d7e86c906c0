"""How messages travel: QoS profiles, intra-process hand-over, message types and network-namespace loss."""
