/*
 * An ARGoS foot-bot controller running the Chapter 4 sleep model compiled to C.
 * Not built by the project's CI (ARGoS is not a dependency); it shows where the sensor
 * readings, the range-and-bearing messages and the wheel commands go.
 *
 *   endocrine compile models/ch4/sleep.endo --target c -o sleep_arbitration.h
 *
 * Build it as any ARGoS controller (CMake with the ARGoS package), with sleep_arbitration.h
 * next to this file. The generated header is plain C99 and compiles as C++ too.
 */
#include <argos3/core/control_interface/ci_controller.h>
#include <argos3/core/utility/math/rng.h>
#include <argos3/plugins/robots/generic/control_interface/ci_differential_steering_actuator.h>
#include <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_proximity_sensor.h>
#include <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_motor_ground_sensor.h>

extern "C" {
#include "sleep_arbitration.h"
}

using namespace argos;

class CSleepController : public CCI_Controller {
public:
   void Init(TConfigurationNode& t_node) override {
      m_pcWheels = GetActuator<CCI_DifferentialSteeringActuator>("differential_steering");
      m_pcProximity = GetSensor<CCI_FootBotProximitySensor>("footbot_proximity");
      m_pcGround = GetSensor<CCI_FootBotMotorGroundSensor>("footbot_motor_ground");
      sleep_arbitration_default_params(&m_sParams);
      /* parameters can be changed here (from the XML, say); then recompute the derived ones */
      sleep_arbitration_update_params(&m_sParams);
      /* a robot's own random stream: derive it from the experiment seed and the robot id */
      sleep_arbitration_init(&m_sState, &m_sParams, std::hash<std::string>()(GetId()));
      m_nTick = 0;
   }

   void ControlStep() override {
      /* 1. sensors -> inputs (booleans as 0/1) */
      sleep_arbitration_inputs in;
      bool bObstacle = false;
      for (const auto& r : m_pcProximity->GetReadings())
         if (r.Value > 0.1) { bObstacle = true; break; }   /* something within ~50 cm */
      bool bNest = false;
      for (const auto& g : m_pcGround->GetReadings())
         if (g.Value < 0.2) bNest = true;                  /* dark floor = nest */
      in.avoiding = (m_bMoving && bObstacle) ? 1.0 : 0.0;
      in.delivered = m_bJustDeposited ? 1.0 : 0.0;
      in.item_visible = m_bItemSeen ? 1.0 : 0.0;         /* from your camera / item logic */
      in.holding = m_bHolding ? 1.0 : 0.0;
      in.at_nest = bNest ? 1.0 : 0.0;

      /* 2. one tick of the hormone controller (no messages in Chapter 4: 0 received) */
      sleep_arbitration_outputs out;
      sleep_arbitration_message emitted;                 /* what a robot with messages would broadcast */
      int code = sleep_arbitration_step(&m_sState, &m_sParams, &in, nullptr, 0, m_nTick++, &out, &emitted);
      if (code != 0) LOGERR << sleep_arbitration_error_where(code) << ": division by zero" << std::endl;

      /* 3. the state selects the behaviour; the behaviours are yours */
      switch (out.state) {
         case SLEEP_ARBITRATION_STATE_SEARCH:   RandomWalkWithAvoidance(); break;
         case SLEEP_ARBITRATION_STATE_APPROACH: ApproachItem(); break;
         case SLEEP_ARBITRATION_STATE_CARRY:
         case SLEEP_ARBITRATION_STATE_RETREAT:  GoHome(); break;
         case SLEEP_ARBITRATION_STATE_REST:     m_pcWheels->SetLinearVelocity(0, 0); break;
      }
   }

   /*
    * With messages (e.g. HIBAS), fill an array of <model>_received from the range-and-bearing
    * sensor each tick -- the sender's last emitted <model>_message, the distance in cm and the
    * bearing in radians (positive to the left) -- pass it with its length to <model>_step, and
    * broadcast the `emit` message it writes with the range-and-bearing actuator.
    */

private:
   void RandomWalkWithAvoidance() { /* ... sets m_bMoving, the wheels ... */ }
   void ApproachItem() { /* ... sets m_bHolding when an item is picked up ... */ }
   void GoHome() { /* ... sets m_bJustDeposited on the tick an item is dropped in the nest ... */ }

   CCI_DifferentialSteeringActuator* m_pcWheels = nullptr;
   CCI_FootBotProximitySensor* m_pcProximity = nullptr;
   CCI_FootBotMotorGroundSensor* m_pcGround = nullptr;
   sleep_arbitration_params m_sParams;
   sleep_arbitration_state m_sState;
   int64_t m_nTick = 0;
   bool m_bMoving = false, m_bJustDeposited = false, m_bItemSeen = false, m_bHolding = false;
};

REGISTER_CONTROLLER(CSleepController, "sleep_controller")
