"""The wire layer: CDR codec, MCAP record layouts and the plant's topic table (no ROS).

Pure Python (numpy for the MCAP index), below the log reader and the ROS layer, so that the
node, the recorder, the log reader and the scenario logs share one definition of each layout.
"""
