/* stub of ARGoS 3 <argos3/core/control_interface/ci_controller.h>: see argos_stub.h */
#include "../../../argos_stub.h"
