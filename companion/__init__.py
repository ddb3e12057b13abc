"""One UAV's companion: the CxBR agent, the vehicle link (MAVSDK) and the team link (Zenoh)."""
