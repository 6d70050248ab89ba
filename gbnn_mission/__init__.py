"""gbnn-mission: GBNN complete-coverage missions for ArduSub vehicles.

The data flows one way, and so do the imports::

    geo input -> grid -> planner -> path -> mission items -> export / transport

with the replanning service on top. Each stage is a sub-package named for what it does.
"""

__version__ = "0.1.0"
