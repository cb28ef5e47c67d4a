/* stub of ARGoS 3 <argos3/core/simulator/loop_functions.h>: see argos_stub.h */
#include "../../../argos_stub.h"
