/* stub of ARGoS 3 <argos3/core/utility/logging/argos_log.h>: see argos_stub.h */
#include "../../../../argos_stub.h"
