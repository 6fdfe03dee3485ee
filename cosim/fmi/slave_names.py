"""Names shared by the exporter, the slave inside an FMU and the importer (no pythonfmu import)."""

#: Parameter of our exported FMUs that carries the component's communication period [s].
PERIOD_PARAMETER = "communication_period"
