"""Run logs (``friction-log/1``, see run-log-v1.md): read and write, streaming.

>>> run = open_run("RUN")                      # doctest: +SKIP
>>> for block in run.sensor_blocks(): ...      # doctest: +SKIP
>>> for fix in run.fixes(): ...                # doctest: +SKIP
"""

from edge_agent.runlog.errors import RunLogError
from edge_agent.runlog.gpslog import NmeaWriter, iter_fixes
from edge_agent.runlog.labels import LABELS_FILE, Label, read_labels, write_labels
from edge_agent.runlog.meta import FORMAT, ApplicatorMeta, RunMeta, read_meta, write_meta
from edge_agent.runlog.run import GPS_FILE, META_FILE, SENSORS_FILE, RunLog, RunWriter, open_run
from edge_agent.runlog.sensors import (
    SENSOR_COLUMNS,
    SensorBlock,
    SensorReader,
    SensorSample,
    SensorWriter,
    read_sensors,
    write_sensors,
)

__all__ = [
    "FORMAT",
    "GPS_FILE",
    "LABELS_FILE",
    "META_FILE",
    "SENSORS_FILE",
    "SENSOR_COLUMNS",
    "ApplicatorMeta",
    "Label",
    "NmeaWriter",
    "RunLog",
    "RunLogError",
    "RunMeta",
    "RunWriter",
    "SensorBlock",
    "SensorReader",
    "SensorSample",
    "SensorWriter",
    "iter_fixes",
    "open_run",
    "read_labels",
    "read_meta",
    "read_sensors",
    "write_labels",
    "write_meta",
    "write_sensors",
]
