/*
 * An ARGoS foot-bot controller run by the Chapter 5 HIBAS model (models/ch5/hibas.endo)
 * compiled to C, with range-and-bearing messages:
 *
 *   endocrine compile models/ch5/hibas.endo --target c -o hibas.h
 *
 * and compiled with -DHIBAS_AREA_SIZE=2 for the two-area arena (CMakeLists.txt does this).
 * The same behaviours as the sleep controller (endocrine_footbot.cpp); what is new:
 *
 * - the floor tells the area: dark floor (grass) is area 0, light floor (wood) area 1, the
 *   grey nest is no area (ground sensors, as for the nest);
 * - each tick the robot broadcasts what the model emitted (preference[K], working_in) and
 *   passes what it received to hibas_step: the range-and-bearing medium delivers what the
 *   neighbours (within rab_range, in line of sight) set on the previous tick, which is what
 *   the model's `received` means;
 * - go_to_area heads north or south (the area's heading, positioning sensor);
 * - the robot's wheel type sets its top speed on each floor (Table 5.2), given in the .argos.
 *
 *   <params>
 *     <behaviour max_speed="20" avoid_range="0.1" />
 *     <wheels nest="20" area0="18.8" area1="30.9" suits="1" />   (a wood wheel)
 *     <areas heading="-90,90" />                              (degrees, world frame)
 *     <model gamma_2="0.1" return_on_any="1" />
 *   </params>
 */
#include "endocrine_footbot.h"

#include <cstring>
#include <sstream>

extern "C" {
#include "hibas.h"
}

using namespace argos;

class CHibasController : public CEndocrineFootBot {
public:
   virtual int NumStates() const { return HIBAS_N_STATES; }
   virtual const char* StateName(int n) const {
      static const char* const kNames[HIBAS_N_STATES] = {"outbound", "search", "approach", "carry", "retreat"};
      return (n >= 0 && n < HIBAS_N_STATES) ? kNames[n] : "?";
   }
   virtual int TargetArea() const { return m_nTarget; }
   virtual int SuitedArea() const { return m_nSuits; }

protected:
   virtual void InitModel(TConfigurationNode& t_node) {
      hibas_default_params(&m_sParams);
      if (NodeExists(t_node, "model")) {
         TConfigurationNode& tM = GetNode(t_node, "model");
         GetNodeAttributeOrDefault(tM, "H_sat", m_sParams.H_sat, m_sParams.H_sat);
         GetNodeAttributeOrDefault(tM, "lambda_1", m_sParams.lambda_1, m_sParams.lambda_1);
         GetNodeAttributeOrDefault(tM, "lambda_2", m_sParams.lambda_2, m_sParams.lambda_2);
         GetNodeAttributeOrDefault(tM, "lambda_3", m_sParams.lambda_3, m_sParams.lambda_3);
         GetNodeAttributeOrDefault(tM, "gamma_1", m_sParams.gamma_1, m_sParams.gamma_1);
         GetNodeAttributeOrDefault(tM, "gamma_2", m_sParams.gamma_2, m_sParams.gamma_2);
         GetNodeAttributeOrDefault(tM, "gamma_3", m_sParams.gamma_3, m_sParams.gamma_3);
         GetNodeAttributeOrDefault(tM, "gamma_4", m_sParams.gamma_4, m_sParams.gamma_4);
         GetNodeAttributeOrDefault(tM, "return_on_any", m_sParams.return_on_any, m_sParams.return_on_any);
      }
      hibas_update_params(&m_sParams);
      /* top speed per floor (cm/s) and the area this wheel type suits (for the metrics) */
      for (int k = 0; k < HIBAS_AREA_SIZE; ++k) m_fAreaSpeed[k] = 20.0;
      m_fNestSpeed = 20.0;
      if (NodeExists(t_node, "wheels")) {
         TConfigurationNode& tW = GetNode(t_node, "wheels");
         GetNodeAttributeOrDefault(tW, "nest", m_fNestSpeed, m_fNestSpeed);
         for (int k = 0; k < HIBAS_AREA_SIZE; ++k) {
            std::ostringstream os;
            os << "area" << k;
            GetNodeAttributeOrDefault(tW, os.str(), m_fAreaSpeed[k], m_fAreaSpeed[k]);
         }
         GetNodeAttributeOrDefault(tW, "suits", m_nSuits, m_nSuits);
      }
      /* the heading to each area from the nest, world frame */
      for (int k = 0; k < HIBAS_AREA_SIZE; ++k) m_fHeading[k] = 0.0;
      if (NodeExists(t_node, "areas")) {
         std::string str;
         GetNodeAttribute(GetNode(t_node, "areas"), "heading", str);
         std::istringstream is(str);
         for (int k = 0; k < HIBAS_AREA_SIZE; ++k) {
            double fDeg = 0.0;
            char c = ',';
            if (k > 0) is >> c;
            is >> fDeg;
            if (is.fail() || c != ',')
               THROW_ARGOSEXCEPTION("<areas heading=...> needs " << HIBAS_AREA_SIZE << " comma-separated angles (degrees), got \"" << str << "\"");
            m_fHeading[k] = fDeg * 3.14159265358979323846 / 180.0;
         }
      }
      if (m_pcRABA == nullptr || m_pcRABS == nullptr)
         THROW_ARGOSEXCEPTION("the HIBAS controller needs the range_and_bearing sensor and actuator (its messages)");
      if (m_pcPosition == nullptr)
         THROW_ARGOSEXCEPTION("the HIBAS controller needs the positioning sensor (to head for an area)");
      if (m_pcRABA->GetSize() != kMessageBytes)
         THROW_ARGOSEXCEPTION("a HIBAS message is " << kMessageBytes << " bytes (" << HIBAS_AREA_SIZE + 1
                              << " doubles): set rab_data_size=\"" << kMessageBytes << "\" on the foot-bot, not "
                              << m_pcRABA->GetSize());
   }

   virtual void ResetModel() {
      hibas_init(&m_sState, &m_sParams, RobotSeed());
      m_nState = m_sState.state;
      m_nTarget = m_sState.chosen;
      m_pcRABA->SetData(Encode(hibas_message()));   /* all zeros until the first tick */
   }

   virtual EBehaviour StepModel() {
      const SItemSense& sItems = GetItemSense();
      hibas_inputs in;
      in.collision = m_bContact ? 1.0 : 0.0;        /* the ring reads anything: within 0.1 m */
      in.picked_up = sItems.PickedUp ? 1.0 : 0.0;
      in.floor = m_nFloor >= 0 ? m_nFloor : 0;       /* dark 0, light 1; no area in the nest */
      in.in_area = m_nFloor >= 0 ? 1.0 : 0.0;
      in.item_visible = sItems.Visible ? 1.0 : 0.0;
      in.holding = sItems.Holding ? 1.0 : 0.0;
      in.delivered = sItems.Delivered ? 1.0 : 0.0;
      in.at_nest = m_bInNest ? 1.0 : 0.0;

      /* what the neighbours broadcast on the previous tick */
      const CCI_RangeAndBearingSensor::TReadings& tRab = m_pcRABS->GetReadings();
      m_vecReceived.resize(tRab.size());
      size_t n = 0;
      for (size_t i = 0; i < tRab.size(); ++i) {
         if (tRab[i].Data.Size() != kMessageBytes) continue;
         Decode(tRab[i].Data, m_vecReceived[n].fields);
         m_vecReceived[n].distance = tRab[i].Range;                        /* cm */
         m_vecReceived[n].bearing = tRab[i].HorizontalBearing.GetValue();  /* rad, left positive */
         ++n;
      }
      hibas_outputs out;
      hibas_message emitted;
      int nCode = hibas_step(&m_sState, &m_sParams, &in, n > 0 ? &m_vecReceived[0] : nullptr, n, m_nTick, &out, &emitted);
      if (nCode != 0)
         LOGERR << GetId() << ": " << hibas_error_where(nCode) << ": division by zero" << std::endl;
      m_pcRABA->SetData(Encode(emitted));
      m_nState = out.state;
      m_nTarget = out.target_area;
      switch (out.state) {
         case HIBAS_STATE_OUTBOUND: return GO_TO_AREA;
         case HIBAS_STATE_SEARCH:   return RANDOM_WALK;
         case HIBAS_STATE_APPROACH: return APPROACH_ITEM;
         case HIBAS_STATE_CARRY:
         case HIBAS_STATE_RETREAT:  return GO_HOME;
         default:                   return GO_HOME;
      }
   }

   virtual double AreaHeading() const {
      return (m_nTarget >= 0 && m_nTarget < HIBAS_AREA_SIZE) ? m_fHeading[m_nTarget] : 0.0;
   }

   virtual double TopSpeed() const {
      if (m_nFloor >= 0 && m_nFloor < HIBAS_AREA_SIZE) return m_fAreaSpeed[m_nFloor];
      return m_fNestSpeed;
   }

private:
   /* a message on the air: the model's doubles, byte for byte (same machine, no conversion) */
   static const size_t kMessageBytes = sizeof(double) * (HIBAS_AREA_SIZE + 1);

   static CByteArray Encode(const hibas_message& s_msg) {
      double af[HIBAS_AREA_SIZE + 1];
      for (int k = 0; k < HIBAS_AREA_SIZE; ++k) af[k] = s_msg.preference[k];
      af[HIBAS_AREA_SIZE] = s_msg.working_in;
      UInt8 aun[sizeof(af)];
      std::memcpy(aun, af, sizeof(af));
      CByteArray c;
      for (size_t i = 0; i < sizeof(aun); ++i) c << aun[i];
      return c;
   }

   static void Decode(const CByteArray& c_data, hibas_message& s_msg) {
      UInt8 aun[kMessageBytes];
      for (size_t i = 0; i < kMessageBytes; ++i) aun[i] = c_data[i];
      double af[HIBAS_AREA_SIZE + 1];
      std::memcpy(af, aun, sizeof(af));
      for (int k = 0; k < HIBAS_AREA_SIZE; ++k) s_msg.preference[k] = af[k];
      s_msg.working_in = af[HIBAS_AREA_SIZE];
   }

   hibas_params m_sParams;
   hibas_state m_sState;
   std::vector<hibas_received> m_vecReceived;
   double m_fAreaSpeed[HIBAS_AREA_SIZE];
   double m_fHeading[HIBAS_AREA_SIZE];
   double m_fNestSpeed = 20.0;
   int m_nSuits = -1;
   int m_nTarget = 0;
};

REGISTER_CONTROLLER(CHibasController, "endocrine_hibas_controller")
