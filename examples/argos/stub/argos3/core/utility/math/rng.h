/* stub of ARGoS 3 <argos3/core/utility/math/rng.h>: see argos_stub.h */
#include "../../../../argos_stub.h"
