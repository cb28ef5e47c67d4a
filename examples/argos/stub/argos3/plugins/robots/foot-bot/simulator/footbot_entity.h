/* stub of ARGoS 3 <argos3/plugins/robots/foot-bot/simulator/footbot_entity.h>: see argos_stub.h */
#include "../../../../../argos_stub.h"
