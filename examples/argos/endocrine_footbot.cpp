/*
 * Sensing and behaviours shared by the endocrine foot-bot controllers (see endocrine_footbot.h).
 */
#include "endocrine_footbot.h"

using namespace argos;
using endocrine_argos::Vec2;
using endocrine_argos::WrapAngle;

static const double kDegree = 3.14159265358979323846 / 180.0;

void CEndocrineFootBot::Init(TConfigurationNode& t_node) {
   try {
      m_pcWheels = GetActuator<CCI_DifferentialSteeringActuator>("differential_steering");
      m_pcProximity = GetSensor<CCI_FootBotProximitySensor>("footbot_proximity");
      m_pcLight = GetSensor<CCI_FootBotLightSensor>("footbot_light");
      m_pcGround = GetSensor<CCI_FootBotMotorGroundSensor>("footbot_motor_ground");
      /* optional: range and bearing (messages; robots beyond the ring's 0.1 m), positioning */
      if (HasSensor("range_and_bearing")) m_pcRABS = GetSensor<CCI_RangeAndBearingSensor>("range_and_bearing");
      if (HasActuator("range_and_bearing")) m_pcRABA = GetActuator<CCI_RangeAndBearingActuator>("range_and_bearing");
      if (HasSensor("positioning")) m_pcPosition = GetSensor<CCI_PositioningSensor>("positioning");

      /* <behaviour max_speed="10" avoid_range="0.1" go_straight="5" delta="0.1"
       *            hard_turn="90" soft_turn="70" no_turn="10" settle_ticks="150" /> */
      if (NodeExists(t_node, "behaviour")) {
         TConfigurationNode& tB = GetNode(t_node, "behaviour");
         double fDeg;
         GetNodeAttributeOrDefault(tB, "max_speed", m_fMaxSpeed, m_fMaxSpeed);
         GetNodeAttributeOrDefault(tB, "avoid_range", m_fAvoidRange, m_fAvoidRange);
         GetNodeAttributeOrDefault(tB, "delta", m_fDelta, m_fDelta);
         fDeg = m_fGoStraight / kDegree; GetNodeAttributeOrDefault(tB, "go_straight", fDeg, fDeg); m_fGoStraight = fDeg * kDegree;
         fDeg = m_fHardTurn / kDegree; GetNodeAttributeOrDefault(tB, "hard_turn", fDeg, fDeg); m_fHardTurn = fDeg * kDegree;
         fDeg = m_fSoftTurn / kDegree; GetNodeAttributeOrDefault(tB, "soft_turn", fDeg, fDeg); m_fSoftTurn = fDeg * kDegree;
         fDeg = m_fNoTurn / kDegree; GetNodeAttributeOrDefault(tB, "no_turn", fDeg, fDeg); m_fNoTurn = fDeg * kDegree;
         GetNodeAttributeOrDefault(tB, "settle_ticks", m_nSettleTicks, m_nSettleTicks);
      }
      if (m_fAvoidRange <= 0.0)
         THROW_ARGOSEXCEPTION("avoid_range must be positive (m), got " << m_fAvoidRange);
      if (m_fAvoidRange > 0.1 && m_pcRABS == nullptr)
         THROW_ARGOSEXCEPTION("avoid_range " << m_fAvoidRange << " m is beyond the proximity ring's 0.1 m: "
                              "robots farther than the ring are seen by range and bearing, so give the "
                              "controller a <range_and_bearing> sensor (walls are still seen at 0.1 m)");
      /* readings of obstacles farther than avoid_range (within the ring) are ignored */
      m_fMinReading = m_fAvoidRange >= 0.1 ? 0.0 : endocrine_argos::ProximityReadingAt(m_fAvoidRange);
      m_pcRNG = CRandom::CreateRNG("argos");
      InitModel(t_node);
   }
   catch (CARGoSException& ex) {
      THROW_ARGOSEXCEPTION_NESTED("Error initializing the endocrine foot-bot controller for robot \"" << GetId() << "\"", ex);
   }
   Reset();
}

void CEndocrineFootBot::Reset() {
   m_nTick = 0;
   m_eTurning = NO_TURN;
   m_eBehaviour = RANDOM_WALK;
   m_nIdleTicks = 0;
   m_fLeft = m_fRight = 0.0;
   m_bMovedLastTick = false;
   m_sItems.Clear();
   ResetModel();
}

uint64_t CEndocrineFootBot::RobotSeed() {
   /* two 32-bit draws from ARGoS's own stream: reproducible from the experiment's seed */
   CRange<UInt32> cAll(0, 0xFFFFFFFFu);
   uint64_t hi = m_pcRNG->Uniform(cAll), lo = m_pcRNG->Uniform(cAll);
   return (hi << 32) ^ lo;
}

/* The foraging example's diffusion vector: the proximity readings summed as vectors; if short
 * and nearly straight ahead, go straight, else head away from it. Readings of obstacles beyond
 * avoid_range are left out; with avoid_range above the ring's 0.1 m, robots up to avoid_range
 * away (range and bearing, centre to centre minus two radii) are added as readings would be. */
Vec2 CEndocrineFootBot::DiffusionVector(bool& b_collision) {
   Vec2 cSum;
   m_bContact = false;
   const CCI_FootBotProximitySensor::TReadings& tProx = m_pcProximity->GetReadings();
   for (size_t i = 0; i < tProx.size(); ++i) {
      if (tProx[i].Value > 0.0) m_bContact = true;
      if (tProx[i].Value > 0.0 && tProx[i].Value >= m_fMinReading)
         cSum += Vec2::Polar(tProx[i].Value, tProx[i].Angle.GetValue());
   }
   if (m_fAvoidRange > 0.1 && m_pcRABS != nullptr) {
      const CCI_RangeAndBearingSensor::TReadings& tRab = m_pcRABS->GetReadings();
      for (size_t i = 0; i < tRab.size(); ++i) {
         double fGap = tRab[i].Range / 100.0 - 2.0 * m_fRobotRadius;   /* cm -> m, body to body */
         if (fGap < 0.1) continue;                                    /* the ring sees it already */
         if (fGap < m_fAvoidRange)
            cSum += Vec2::Polar(endocrine_argos::ProximityReadingAt(fGap), tRab[i].HorizontalBearing.GetValue());
      }
   }
   double fAngle = cSum.Angle();
   if (fAngle >= -m_fGoStraight && fAngle <= m_fGoStraight && cSum.Length() < m_fDelta) {
      b_collision = false;
      return Vec2(1.0, 0.0);
   }
   b_collision = true;
   return -cSum.Normalized();
}

/* The foraging example's phototaxis vector: unit vector to the light, or zero when unseen. */
Vec2 CEndocrineFootBot::VectorToLight() {
   Vec2 cSum;
   const CCI_FootBotLightSensor::TReadings& tLight = m_pcLight->GetReadings();
   for (size_t i = 0; i < tLight.size(); ++i)
      cSum += Vec2::Polar(tLight[i].Value, tLight[i].Angle.GetValue());
   return cSum.Length() > 0.0 ? Vec2::Polar(1.0, cSum.Angle()) : Vec2();
}

/* The nest is grey (0.5): the robot is in it when both back ground sensors (2, 3) read grey,
 * as in the foraging example. The Chapter 5 areas are dark (< 0.25) and light (> 0.75). */
void CEndocrineFootBot::SenseGround() {
   const CCI_FootBotMotorGroundSensor::TReadings& tG = m_pcGround->GetReadings();
   double a = tG[2].Value, b = tG[3].Value;
   m_bInNest = a > 0.25 && a < 0.75 && b > 0.25 && b < 0.75;
   if (a <= 0.25 && b <= 0.25) m_nFloor = 0;
   else if (a >= 0.75 && b >= 0.75) m_nFloor = 1;
   else m_nFloor = -1;
}

/* The foraging example's SetWheelSpeedsFromVector: no turn, soft turn (both wheels forward,
 * one faster) up to hard_turn degrees off, turn in place beyond; hysteresis between them. */
void CEndocrineFootBot::SetWheelSpeedsFromVector(const Vec2& c_heading) {
   double fAngle = WrapAngle(c_heading.Angle());
   double fAbs = std::fabs(fAngle);
   double fTop = TopSpeed();
   double fBase = std::min(c_heading.Length(), fTop);
   if (m_eTurning == HARD_TURN && fAbs <= m_fSoftTurn) m_eTurning = SOFT_TURN;
   if (m_eTurning == SOFT_TURN) {
      if (fAbs > m_fHardTurn) m_eTurning = HARD_TURN;
      else if (fAbs <= m_fNoTurn) m_eTurning = NO_TURN;
   }
   if (m_eTurning == NO_TURN) {
      if (fAbs > m_fHardTurn) m_eTurning = HARD_TURN;
      else if (fAbs > m_fNoTurn) m_eTurning = SOFT_TURN;
   }
   double f1 = fBase, f2 = fBase;
   if (m_eTurning == SOFT_TURN) {
      double fFactor = (m_fHardTurn - fAbs) / m_fHardTurn;
      f1 = fBase - fBase * (1.0 - fFactor);
      f2 = fBase + fBase * (1.0 - fFactor);
   }
   else if (m_eTurning == HARD_TURN) {
      f1 = -fTop;
      f2 = fTop;
   }
   if (fAngle > 0.0) { m_fLeft = f1; m_fRight = f2; }   /* turn left */
   else { m_fLeft = f2; m_fRight = f1; }                /* turn right */
   m_pcWheels->SetLinearVelocity(m_fLeft, m_fRight);
}

/* The weight of the goal (item, light, area) against the unit avoidance vector. The foraging
 * example adds both at full weight; then an obstacle straight between the robot and its goal
 * (a resting robot in front of the nest light, two robots approaching one item face to face)
 * cancels the sum, the robot stands still and stays so: a deadlock seen in the first runs here.
 * While avoiding, the goal counts half, so the sum never vanishes and avoidance wins. */
double CEndocrineFootBot::GoalWeight(bool b_collision) const {
   return b_collision ? 0.5 : 1.0;
}

void CEndocrineFootBot::Run(EBehaviour e_behaviour) {
   if (e_behaviour != IDLE) m_nIdleTicks = 0;
   bool bCollision = false;
   double fTop = TopSpeed();
   switch (e_behaviour) {
      case RANDOM_WALK: {
         /* straight on, diffusing away from obstacles; in the nest, away from the light too */
         Vec2 cDiff = DiffusionVector(bCollision);
         if (m_bInNest) SetWheelSpeedsFromVector(cDiff * fTop - VectorToLight() * (fTop * 0.25));
         else SetWheelSpeedsFromVector(cDiff * fTop);
         break;
      }
      case APPROACH_ITEM: {
         Vec2 cDiff = DiffusionVector(bCollision);
         Vec2 cItem = m_sItems.Visible ? Vec2::Polar(1.0, m_sItems.Bearing) : Vec2();
         SetWheelSpeedsFromVector(cDiff * fTop + cItem * (fTop * GoalWeight(bCollision)));
         break;
      }
      case GO_HOME: {
         Vec2 cDiff = DiffusionVector(bCollision);
         SetWheelSpeedsFromVector(cDiff * fTop + VectorToLight() * (fTop * GoalWeight(bCollision)));
         break;
      }
      case GO_TO_AREA: {
         Vec2 cDiff = DiffusionVector(bCollision);
         Vec2 cTo;
         if (m_pcPosition != nullptr) {
            CRadians cZ, cY, cX;
            m_pcPosition->GetReading().Orientation.ToEulerAngles(cZ, cY, cX);
            cTo = Vec2::Polar(1.0, WrapAngle(AreaHeading() - cZ.GetValue()));
         }
         else {
            cTo = -VectorToLight();   /* without a position: away from the nest light */
         }
         SetWheelSpeedsFromVector(cDiff * fTop + cTo * (fTop * GoalWeight(bCollision)));
         break;
      }
      case IDLE: {
         /* drive on into the nest (towards the light) until the robot has been in it for
          * settle_ticks, then stop: a robot resting at the nest edge would block it (the
          * foraging example's minimum_search_for_place_in_nest_time does the same) */
         if (m_nIdleTicks < m_nSettleTicks) {
            if (m_bInNest) ++m_nIdleTicks;
            Vec2 cDiff = DiffusionVector(bCollision);
            SetWheelSpeedsFromVector(cDiff * fTop + VectorToLight() * (fTop * GoalWeight(bCollision)));
         }
         else {
            m_eTurning = NO_TURN;
            m_fLeft = m_fRight = 0.0;
            m_pcWheels->SetLinearVelocity(0.0, 0.0);
         }
         break;
      }
   }
   (void)bCollision;
   m_bMovedLastTick = (m_fLeft != 0.0 || m_fRight != 0.0);
}

void CEndocrineFootBot::ControlStep() {
   SenseGround();
   /* The avoiding and contact inputs of this tick come from this tick's proximity readings:
    * compute them before the model runs (the behaviour recomputes the same vector). */
   bool bCollision = false;
   Vec2 cAway = DiffusionVector(bCollision);
   /* avoiding: the diffusion vector makes the robot turn away from something (an obstacle
    * behind it, say, sets the flag in the foraging example but leaves the heading straight);
    * a robot stopped at rest avoids nothing */
   bool bStopped = (m_eBehaviour == IDLE && m_nIdleTicks >= m_nSettleTicks);
   m_bAvoiding = bCollision && std::fabs(cAway.Angle()) > m_fGoStraight && !bStopped;
   m_eBehaviour = StepModel();
   Run(m_eBehaviour);
   ++m_nTick;
}
