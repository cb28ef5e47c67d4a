/* stub of ARGoS 3 <argos3/plugins/robots/generic/control_interface/ci_range_and_bearing_sensor.h>: see argos_stub.h */
#include "../../../../../argos_stub.h"
