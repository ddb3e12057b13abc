"""The ground station, the recorder/replayer and the `skyscout` command line."""
