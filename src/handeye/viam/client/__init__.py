"""The workstation's client of a Viam machine: connection, `calibrate --viam`, the touch test.

`connection` finds the address and API key and opens a `RobotClient`; `backend` is the
capture backend of `handeye calibrate --viam`; `touch` the touch-test procedure of
`handeye touch-test`. `handeye capture-intrinsics` captures through `handeye.viam.camera`.
"""

from handeye.viam.client.connection import Connection, connect, connection_from_env

__all__ = ["Connection", "connect", "connection_from_env"]
