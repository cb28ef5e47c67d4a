/* stub of ARGoS 3 <argos3/core/utility/configuration/argos_configuration.h>: see argos_stub.h */
#include "../../../../argos_stub.h"
