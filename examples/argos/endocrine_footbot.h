/*
 * The foot-bot side of an endocrine controller in ARGoS 3: sensing, the behaviours and what
 * the loop functions need to know. A model's own controller (sleep_controller.cpp,
 * hibas_controller.cpp) derives from CEndocrineFootBot, turns the sensed quantities into the
 * model's inputs, calls the generated <model>_step and returns the behaviour its state selects.
 *
 * The behaviours are those of ARGoS's own foraging example (argos3-examples,
 * controllers/footbot_foraging): obstacle avoidance by a "diffusion" vector summed from the
 * proximity ring, wheel speeds from a heading vector with no/soft/hard turns, phototaxis to a
 * light above the nest, the nest known from the floor colour under the back ground sensors.
 * Items are handled by the loop functions (endocrine_loop_functions.cpp), as in that example:
 * they pick an item up when an approaching robot reaches it, drop it when a carrier is in the
 * nest, and play the robot's item camera (the nearest free item within camera_range).
 */
#ifndef ENDOCRINE_FOOTBOT_H
#define ENDOCRINE_FOOTBOT_H

#include <argos3/core/control_interface/ci_controller.h>
#include <argos3/core/utility/configuration/argos_configuration.h>
#include <argos3/core/utility/logging/argos_log.h>
#include <argos3/core/utility/math/rng.h>
#include <argos3/plugins/robots/generic/control_interface/ci_differential_steering_actuator.h>
#include <argos3/plugins/robots/generic/control_interface/ci_range_and_bearing_sensor.h>
#include <argos3/plugins/robots/generic/control_interface/ci_range_and_bearing_actuator.h>
#include <argos3/plugins/robots/generic/control_interface/ci_positioning_sensor.h>
#include <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_proximity_sensor.h>
#include <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_light_sensor.h>
#include <argos3/plugins/robots/foot-bot/control_interface/ci_footbot_motor_ground_sensor.h>

#include <cmath>
#include <cstdint>
#include <string>

namespace endocrine_argos {

/* A plain 2D vector (metres or unitless), so the behaviour code reads like the maths. */
struct Vec2 {
   double x = 0.0, y = 0.0;
   Vec2() {}
   Vec2(double fx, double fy) : x(fx), y(fy) {}
   static Vec2 Polar(double len, double ang) { return Vec2(len * std::cos(ang), len * std::sin(ang)); }
   double Length() const { return std::sqrt(x * x + y * y); }
   double Angle() const { return std::atan2(y, x); }
   Vec2 operator+(const Vec2& o) const { return Vec2(x + o.x, y + o.y); }
   Vec2 operator-(const Vec2& o) const { return Vec2(x - o.x, y - o.y); }
   Vec2 operator-() const { return Vec2(-x, -y); }
   Vec2 operator*(double k) const { return Vec2(x * k, y * k); }
   Vec2& operator+=(const Vec2& o) { x += o.x; y += o.y; return *this; }
   Vec2 Normalized() const { double l = Length(); return l > 0 ? Vec2(x / l, y / l) : Vec2(); }
};

/* Wraps an angle to (-pi, pi]. */
inline double WrapAngle(double a) {
   const double kPi = 3.14159265358979323846;
   while (a > kPi) a -= 2 * kPi;
   while (a <= -kPi) a += 2 * kPi;
   return a;
}

/* The foot-bot proximity reading for an obstacle at distance d (m) from the sensor, from
 * ARGoS's footbot_proximity_default_sensor.cpp: 1 below 0.0099 m, else 0.0100527/(d+0.000163).
 * The ring's range is 0.1 m (PROXIMITY_SENSOR_RING_RANGE in footbot_entity.cpp): nothing
 * farther reads more than 0. */
inline double ProximityReadingAt(double d) {
   return d < 0.009889556 ? 1.0 : 0.0100527 / (d + 0.000163144);
}

}  // namespace endocrine_argos

/* What the loop functions tell a robot each tick: they hold the items. */
struct SItemSense {
   bool Holding = false;     /* carrying an item */
   bool PickedUp = false;    /* picked one up this tick */
   bool Delivered = false;   /* dropped one in the nest this tick */
   bool Visible = false;     /* a free item within camera range (its nearest) */
   double Bearing = 0.0;     /* where that item is, in the robot's frame: rad, positive left */
   double Distance = 0.0;    /* m */
   int HeldIdx = -1;         /* which item is carried */
   void Clear() { *this = SItemSense(); }
};

class CEndocrineFootBot : public argos::CCI_Controller {
public:
   enum EBehaviour { RANDOM_WALK = 0, APPROACH_ITEM, GO_HOME, IDLE, GO_TO_AREA };

   CEndocrineFootBot() {}
   virtual ~CEndocrineFootBot() {}

   /* Reads the behaviour parameters (<behaviour .../> under <params>), then InitModel. */
   virtual void Init(argos::TConfigurationNode& t_node);
   /* Sense, one tick of the model (StepModel), then run the selected behaviour. */
   virtual void ControlStep();
   virtual void Reset();

   /* --- for the loop functions --- */
   SItemSense& GetItemSense() { return m_sItems; }
   const SItemSense& GetItemSense() const { return m_sItems; }
   /* true while the robot runs approach_item: only then does it pick an item up */
   bool WantsItem() const { return m_eBehaviour == APPROACH_ITEM; }
   int StateIndex() const { return m_nState; }
   virtual int NumStates() const = 0;
   virtual const char* StateName(int n_state) const = 0;
   /* the wheel speeds commanded this tick, cm/s */
   double LeftSpeed() const { return m_fLeft; }
   double RightSpeed() const { return m_fRight; }
   bool InNest() const { return m_bInNest; }
   /* this tick's avoiding and contact readings (the model inputs of Chapters 4 and 5) */
   bool Avoiding() const { return m_bAvoiding; }
   bool Contact() const { return m_bContact; }
   /* the area the robot works in or heads for, and the area its wheels suit (Chapter 5's
    * categorisation); -1 where the model has no areas */
   virtual int TargetArea() const { return -1; }
   virtual int SuitedArea() const { return -1; }

protected:
   /* Called once from Init with the <params> node; read the model's parameters there. */
   virtual void InitModel(argos::TConfigurationNode& t_node) = 0;
   /* Reset the model's state (Reset and the end of Init). */
   virtual void ResetModel() = 0;
   /* One tick of the model: the inputs from the m_b.../m_n... fields below, returns the
    * behaviour to run; sets m_nState. */
   virtual EBehaviour StepModel() = 0;
   /* Where GO_TO_AREA heads, in the world frame (rad); only models that use it override it. */
   virtual double AreaHeading() const { return 0.0; }
   /* This robot's top speed on the floor under it (cm/s): the heterogeneous robots of
    * Chapter 5 override it. */
   virtual double TopSpeed() const { return m_fMaxSpeed; }

   /* A robot seed for the model's random stream, derived from the experiment's seed. */
   uint64_t RobotSeed();

   /* --- what was sensed this tick --- */
   bool m_bAvoiding = false;   /* the diffusion vector turned the robot away from something */
   bool m_bContact = false;    /* the proximity ring reads anything (an obstacle within 0.1 m) */
   bool m_bInNest = false;     /* both back ground sensors on the nest grey */
   int m_nFloor = -1;          /* the floor type under the back sensors: 0 dark, 1 light, -1 nest/mixed */
   bool m_bMovedLastTick = false;
   int64_t m_nTick = 0;
   int m_nState = 0;

   /* sensors and actuators (the optional ones are null when the .argos does not give them) */
   argos::CCI_DifferentialSteeringActuator* m_pcWheels = nullptr;
   argos::CCI_FootBotProximitySensor* m_pcProximity = nullptr;
   argos::CCI_FootBotLightSensor* m_pcLight = nullptr;
   argos::CCI_FootBotMotorGroundSensor* m_pcGround = nullptr;
   argos::CCI_RangeAndBearingSensor* m_pcRABS = nullptr;
   argos::CCI_RangeAndBearingActuator* m_pcRABA = nullptr;
   argos::CCI_PositioningSensor* m_pcPosition = nullptr;
   argos::CRandom::CRNG* m_pcRNG = nullptr;

private:
   endocrine_argos::Vec2 DiffusionVector(bool& b_collision);
   endocrine_argos::Vec2 VectorToLight();
   void SenseGround();
   void SetWheelSpeedsFromVector(const endocrine_argos::Vec2& c_heading);
   double GoalWeight(bool b_collision) const;
   void Run(EBehaviour e_behaviour);

   /* behaviour parameters (ARGoS's foraging example's values by default) */
   double m_fMaxSpeed = 10.0;          /* cm/s */
   double m_fAvoidRange = 0.1;         /* m: obstacles nearer than this are avoided */
   double m_fGoStraight = 5.0 * 3.14159265358979323846 / 180.0;  /* rad, half range */
   double m_fDelta = 0.1;              /* diffusion vector length that counts as an obstacle */
   double m_fHardTurn = 90.0 * 3.14159265358979323846 / 180.0;
   double m_fSoftTurn = 70.0 * 3.14159265358979323846 / 180.0;
   double m_fNoTurn = 10.0 * 3.14159265358979323846 / 180.0;
   int m_nSettleTicks = 150;           /* ticks in the nest an idle robot drives on before it stops */
   double m_fRobotRadius = 0.085;      /* m: for range-and-bearing distances */
   double m_fMinReading = 0.0;         /* proximity readings below this are ignored */

   enum ETurning { NO_TURN = 0, SOFT_TURN, HARD_TURN } m_eTurning = NO_TURN;
   EBehaviour m_eBehaviour = RANDOM_WALK;
   int m_nIdleTicks = 0;
   double m_fLeft = 0.0, m_fRight = 0.0;
   SItemSense m_sItems;
};

#endif
