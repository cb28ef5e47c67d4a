/* stub of ARGoS 3 <argos3/plugins/robots/generic/control_interface/ci_differential_steering_actuator.h>: see argos_stub.h */
#include "../../../../../argos_stub.h"
