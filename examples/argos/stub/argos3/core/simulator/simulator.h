/* stub of ARGoS 3 <argos3/core/simulator/simulator.h>: see argos_stub.h */
#include "../../../argos_stub.h"
