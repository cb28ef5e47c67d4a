/*
 * An ARGoS foot-bot controller run by the Chapter 4 sleep model (models/ch4/sleep.endo)
 * compiled to C:
 *
 *   endocrine compile models/ch4/sleep.endo --target c -o sleep_arbitration.h
 *
 * (run_replicates.sh does this and builds the plugin; see docs/embedding.md.) The behaviours
 * (avoidance, phototaxis, nest detection) are in endocrine_footbot.cpp; this file only turns
 * the sensed quantities into the model's inputs and its state into a behaviour.
 *
 * The .argos file names the library and the tag "endocrine_sleep_controller":
 *
 *   <endocrine_sleep_controller id="sleep" library="build/libendocrine_argos">
 *     ... sensors and actuators ...
 *     <params>
 *       <behaviour max_speed="10" avoid_range="0.1" />
 *       <model gamma_A="0.2" A_in_search_only="0" />   (any of the model's parameters)
 *     </params>
 */
#include "endocrine_footbot.h"

extern "C" {
#include "sleep_arbitration.h"
}

using namespace argos;

class CSleepController : public CEndocrineFootBot {
public:
   virtual int NumStates() const { return SLEEP_ARBITRATION_N_STATES; }
   virtual const char* StateName(int n) const {
      static const char* const kNames[SLEEP_ARBITRATION_N_STATES] = {"search", "approach", "carry", "retreat", "rest"};
      return (n >= 0 && n < SLEEP_ARBITRATION_N_STATES) ? kNames[n] : "?";
   }

protected:
   virtual void InitModel(TConfigurationNode& t_node) {
      sleep_arbitration_default_params(&m_sParams);
      if (NodeExists(t_node, "model")) {
         TConfigurationNode& tM = GetNode(t_node, "model");
         GetNodeAttributeOrDefault(tM, "H_sat", m_sParams.H_sat, m_sParams.H_sat);
         GetNodeAttributeOrDefault(tM, "lambda_A", m_sParams.lambda_A, m_sParams.lambda_A);
         GetNodeAttributeOrDefault(tM, "gamma_A", m_sParams.gamma_A, m_sParams.gamma_A);
         GetNodeAttributeOrDefault(tM, "alpha_h", m_sParams.alpha_h, m_sParams.alpha_h);
         GetNodeAttributeOrDefault(tM, "lambda_h", m_sParams.lambda_h, m_sParams.lambda_h);
         GetNodeAttributeOrDefault(tM, "gamma_h", m_sParams.gamma_h, m_sParams.gamma_h);
         GetNodeAttributeOrDefault(tM, "lambda_S", m_sParams.lambda_S, m_sParams.lambda_S);
         GetNodeAttributeOrDefault(tM, "gamma_S", m_sParams.gamma_S, m_sParams.gamma_S);
         GetNodeAttributeOrDefault(tM, "sleep_check_after_deposit", m_sParams.sleep_check_after_deposit,
                                   m_sParams.sleep_check_after_deposit);
         /* the readings of models/ch4/readings.toml (docs/fidelity/ch4.md) */
         GetNodeAttributeOrDefault(tM, "A_source", m_sParams.A_source, m_sParams.A_source);
         GetNodeAttributeOrDefault(tM, "A_in_search_only", m_sParams.A_in_search_only, m_sParams.A_in_search_only);
         GetNodeAttributeOrDefault(tM, "approach_is_search", m_sParams.approach_is_search,
                                   m_sParams.approach_is_search);
         GetNodeAttributeOrDefault(tM, "hunger_init", m_sParams.hunger_init, m_sParams.hunger_init);
      }
      sleep_arbitration_update_params(&m_sParams);
   }

   virtual void ResetModel() {
      sleep_arbitration_init(&m_sState, &m_sParams, RobotSeed());
      m_nState = m_sState.state;
   }

   virtual EBehaviour StepModel() {
      /* 1. sensors -> inputs (booleans as 0/1) */
      const SItemSense& sItems = GetItemSense();
      sleep_arbitration_inputs in;
      in.avoiding = m_bAvoiding ? 1.0 : 0.0;          /* the diffusion vector turned the robot */
      in.delivered = sItems.Delivered ? 1.0 : 0.0;    /* dropped in the nest this tick (loop functions) */
      in.item_visible = sItems.Visible ? 1.0 : 0.0;   /* the item camera (loop functions) */
      in.holding = sItems.Holding ? 1.0 : 0.0;
      in.at_nest = m_bInNest ? 1.0 : 0.0;             /* back ground sensors on the nest grey */
      in.collision = m_bContact ? 1.0 : 0.0;          /* the ring reads anything: within 0.1 m */

      /* 2. one tick of the hormone controller (Chapter 4 has no messages) */
      sleep_arbitration_outputs out;
      sleep_arbitration_message emitted;
      int nCode = sleep_arbitration_step(&m_sState, &m_sParams, &in, nullptr, 0, m_nTick, &out, &emitted);
      if (nCode != 0)
         LOGERR << GetId() << ": " << sleep_arbitration_error_where(nCode) << ": division by zero" << std::endl;
      m_nState = out.state;

      /* 3. the state selects the behaviour */
      switch (out.state) {
         case SLEEP_ARBITRATION_STATE_SEARCH:   return RANDOM_WALK;
         case SLEEP_ARBITRATION_STATE_APPROACH: return APPROACH_ITEM;
         case SLEEP_ARBITRATION_STATE_CARRY:
         case SLEEP_ARBITRATION_STATE_RETREAT:  return GO_HOME;
         case SLEEP_ARBITRATION_STATE_REST:     return IDLE;
         default:                               return IDLE;
      }
   }

private:
   sleep_arbitration_params m_sParams;
   sleep_arbitration_state m_sState;
};

REGISTER_CONTROLLER(CSleepController, "endocrine_sleep_controller")
