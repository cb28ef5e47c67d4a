/* stub of ARGoS 3 <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_light_sensor.h>: see argos_stub.h */
#include "../../../../../argos_stub.h"
