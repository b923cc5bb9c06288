"""The Drake package ``spacebot`` (package.xml, the robot, the system, the tasks).

Installed as ``spacebot.models``; ``spacebot.config.files.MODELS_DIR`` finds it.
"""
