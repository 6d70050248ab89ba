"""Vehicles to test against: a mock ArduSub that behaves as docs/spec ardusub.md measured, and a
launcher for a real ArduSub SITL binary.

>>> from sitl.mock_vehicle import MockVehicle
>>> with MockVehicle(speedup=10) as v:   # listens on a free 127.0.0.1 TCP port
...     url = v.url                      # "tcpout://127.0.0.1:PORT" for gbnn_mission.transport
"""
