"""Hardware: transports (VISA, serial, scripted), drivers that receive a transport, and the rig."""
