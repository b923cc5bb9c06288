"""The Drake package ``spacebot`` (package.xml, the robot, the system, the tasks).

Installed as ``spacebot.models``; ``spacebot.config.schema.MODELS_DIR`` finds it.
"""
