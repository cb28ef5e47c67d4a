/*
 * Loop functions for the endocrine foraging experiments (see endocrine_loop_functions.h).
 *
 * Each tick: PreStep (before the robots sense and act) drops carried items in the nest, lets a
 * robot that approaches an item pick it up when it reaches it, and tells each robot about the
 * nearest free item within camera range; PostStep (after the controllers ran) charges energy
 * for what each robot was commanded to do (thesis section 4: 8 per second driving forward,
 * 4 turning in place, 1 stationary, +2 while carrying), counts the time in each model state
 * and the time blocked (commanded forward but moved less than a quarter of that), and writes
 * the samples. At the end of the run it appends one row to the summary CSV.
 */
#include "endocrine_loop_functions.h"

#include <argos3/core/simulator/simulator.h>
#include <argos3/core/utility/configuration/argos_configuration.h>
#include <argos3/plugins/robots/foot-bot/simulator/footbot_entity.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

using namespace argos;

CEndocrineLoopFunctions::SRect CEndocrineLoopFunctions::ParseRect(const std::string& str) const {
   SRect s;
   char cComma1 = 0, cComma2 = 0, cComma3 = 0;
   std::istringstream is(str);
   is >> s.x0 >> cComma1 >> s.y0 >> cComma2 >> s.x1 >> cComma3 >> s.y1;
   if (is.fail() || cComma1 != ',' || cComma2 != ',' || cComma3 != ',' || s.x1 <= s.x0 || s.y1 <= s.y0)
      THROW_ARGOSEXCEPTION("expected a rectangle \"xmin,ymin,xmax,ymax\" (m) with xmin < xmax, ymin < ymax, got \"" << str << "\"");
   return s;
}

void CEndocrineLoopFunctions::Init(TConfigurationNode& t_tree) {
   try {
      TConfigurationNode& t = GetNode(t_tree, "foraging");
      GetNodeAttributeOrDefault(t, "arena", m_strArena, m_strArena);
      if (m_strArena != "octagon" && m_strArena != "rect")
         THROW_ARGOSEXCEPTION("arena must be \"octagon\" or \"rect\", got \"" << m_strArena << "\"");
      GetNodeAttributeOrDefault(t, "apothem", m_fApothem, m_fApothem);
      std::string strRect;
      GetNodeAttribute(t, "nest", strRect);
      m_sNest = ParseRect(strRect);
      m_vecAreas.clear();
      for (int k = 0; k < 8; ++k) {
         std::ostringstream osName;
         osName << "area" << k;
         if (!NodeAttributeExists(t, osName.str() + "_rect")) break;
         SArea sArea;
         GetNodeAttribute(t, osName.str() + "_rect", strRect);
         sArea.Rect = ParseRect(strRect);
         GetNodeAttribute(t, osName.str() + "_items", sArea.Items);
         GetNodeAttributeOrDefault(t, osName.str() + "_grey", sArea.Grey, sArea.Grey);
         if (sArea.Items < 0) THROW_ARGOSEXCEPTION(osName.str() << "_items must be >= 0");
         m_vecAreas.push_back(sArea);
      }
      if (m_vecAreas.empty()) THROW_ARGOSEXCEPTION("give at least one item area: area0_rect and area0_items");
      GetNodeAttributeOrDefault(t, "item_value", m_fItemValue, m_fItemValue);
      GetNodeAttributeOrDefault(t, "camera_range", m_fCamera, m_fCamera);
      GetNodeAttributeOrDefault(t, "pick_range", m_fPick, m_fPick);
      GetNodeAttributeOrDefault(t, "robot_radius", m_fRadius, m_fRadius);
      GetNodeAttributeOrDefault(t, "respawn", m_bRespawn, m_bRespawn);
      GetNodeAttributeOrDefault(t, "stop_when_all_delivered", m_bStopAll, m_bStopAll);
      GetNodeAttributeOrDefault(t, "energy_forward", m_fEForward, m_fEForward);
      GetNodeAttributeOrDefault(t, "energy_turning", m_fETurning, m_fETurning);
      GetNodeAttributeOrDefault(t, "energy_stationary", m_fEStill, m_fEStill);
      GetNodeAttributeOrDefault(t, "energy_carrying", m_fECarry, m_fECarry);
      GetNodeAttributeOrDefault(t, "tick_seconds", m_fDt, m_fDt);
      GetNodeAttributeOrDefault(t, "sample_every", m_nSampleEvery, m_nSampleEvery);
      GetNodeAttributeOrDefault(t, "label", m_strLabel, m_strLabel);
      GetNodeAttributeOrDefault(t, "summary", m_strSummary, m_strSummary);
      GetNodeAttributeOrDefault(t, "timeseries", m_strTimeseries, m_strTimeseries);
      GetNodeAttributeOrDefault(t, "positions", m_strPositions, m_strPositions);
      if (m_nSampleEvery <= 0) THROW_ARGOSEXCEPTION("sample_every must be positive");
      m_pcRNG = CRandom::CreateRNG("argos");
   }
   catch (CARGoSException& ex) {
      THROW_ARGOSEXCEPTION_NESTED("Error initializing the endocrine_foraging loop functions", ex);
   }
   Reset();
}

bool CEndocrineLoopFunctions::InArena(double x, double y, double f_margin) const {
   if (m_strArena == "octagon") {
      double a = m_fApothem - f_margin;
      return std::fabs(x) <= a && std::fabs(y) <= a && std::fabs(x) + std::fabs(y) <= a * std::sqrt(2.0);
   }
   return true;   /* "rect": the walls of the .argos bound the areas */
}

void CEndocrineLoopFunctions::PlaceItem(SItem& s_item) {
   const SRect& r = m_vecAreas[s_item.Area].Rect;
   /* uniformly in the area's rectangle, inside the arena (10 cm from the walls), not in the nest */
   for (int nTry = 0; nTry < 10000; ++nTry) {
      double x = m_pcRNG->Uniform(CRange<Real>(r.x0, r.x1));
      double y = m_pcRNG->Uniform(CRange<Real>(r.y0, r.y1));
      if (InArena(x, y, 0.1) && !InNest(x, y)) { s_item.x = x; s_item.y = y; s_item.State = 0; return; }
   }
   THROW_ARGOSEXCEPTION("could not place an item in area " << s_item.Area << ": is its rectangle inside the arena and outside the nest?");
}

void CEndocrineLoopFunctions::OpenOutputs() {
   if (m_cTimeseries.is_open()) m_cTimeseries.close();
   if (m_cPositions.is_open()) m_cPositions.close();
   if (!m_strTimeseries.empty()) {
      m_cTimeseries.open(m_strTimeseries.c_str(), std::ios_base::trunc | std::ios_base::out);
      if (!m_cTimeseries) THROW_ARGOSEXCEPTION("cannot write " << m_strTimeseries);
   }
   if (!m_strPositions.empty()) {
      m_cPositions.open(m_strPositions.c_str(), std::ios_base::trunc | std::ios_base::out);
      if (!m_cPositions) THROW_ARGOSEXCEPTION("cannot write " << m_strPositions);
      m_cPositions << "tick,kind,id,x,y,state,holding,yaw,left,right\n";
   }
}

void CEndocrineLoopFunctions::Reset() {
   m_vecItems.clear();
   for (size_t k = 0; k < m_vecAreas.size(); ++k)
      for (int i = 0; i < m_vecAreas[k].Items; ++i) {
         SItem s;
         s.Area = static_cast<int>(k);
         PlaceItem(s);
         m_vecItems.push_back(s);
      }
   m_vecRobots.clear();
   m_nTicks = 0;
   m_nDelivered = m_nPicked = 0;
   m_vecDeliveredPerArea.assign(m_vecAreas.size(), 0);
   m_bCategorise = false;
   m_fCorrectSum = 0.0;
   m_bWritten = false;
   OpenOutputs();
}

void CEndocrineLoopFunctions::Destroy() {
   if (!m_bWritten) PostExperiment();
   if (m_cTimeseries.is_open()) m_cTimeseries.close();
   if (m_cPositions.is_open()) m_cPositions.close();
}

CColor CEndocrineLoopFunctions::GetFloorColor(const CVector2& c_pos) {
   double x = c_pos.GetX(), y = c_pos.GetY();
   if (InNest(x, y)) return CColor::GRAY50;
   for (size_t k = 0; k < m_vecAreas.size(); ++k)
      if (m_vecAreas[k].Rect.Contains(x, y)) {
         UInt8 un = static_cast<UInt8>(std::max(0.0, std::min(1.0, m_vecAreas[k].Grey)) * 255.0 + 0.5);
         return CColor(un, un, un);
      }
   return CColor::WHITE;
}

/* Positions and headings from the physics; the controllers, once, in id order. */
void CEndocrineLoopFunctions::UpdateRobots() {
   CSpace::TMapPerType& tBots = GetSpace().GetEntitiesByType("foot-bot");
   bool bFirst = m_vecRobots.empty();
   if (bFirst) m_vecRobots.resize(tBots.size());
   size_t i = 0;
   for (CSpace::TMapPerType::iterator it = tBots.begin(); it != tBots.end(); ++it, ++i) {
      CFootBotEntity& cBot = *any_cast<CFootBotEntity*>(it->second);
      SRobot& r = m_vecRobots[i];
      if (bFirst) {
         r.Controller = dynamic_cast<CEndocrineFootBot*>(&cBot.GetControllableEntity().GetController());
         if (r.Controller == nullptr)
            THROW_ARGOSEXCEPTION("robot \"" << cBot.GetId() << "\" does not run an endocrine controller (CEndocrineFootBot)");
         m_nStates = r.Controller->NumStates();
         r.StateTicks.assign(m_nStates, 0.0);
         if (r.Controller->SuitedArea() >= 0) m_bCategorise = true;
         if (m_vecStateNames.empty())
            for (int s = 0; s < m_nStates; ++s) m_vecStateNames.push_back(r.Controller->StateName(s));
      }
      const CVector3& cPos = cBot.GetEmbodiedEntity().GetOriginAnchor().Position;
      CRadians cZ, cY, cX;
      cBot.GetEmbodiedEntity().GetOriginAnchor().Orientation.ToEulerAngles(cZ, cY, cX);
      r.x = cPos.GetX();
      r.y = cPos.GetY();
      r.yaw = cZ.GetValue();
   }
   if (bFirst && m_cTimeseries.is_open()) {
      m_cTimeseries << "tick,delivered,picked,energy";
      for (int s = 0; s < m_nStates; ++s) m_cTimeseries << ",n_" << m_vecStateNames[s];
      m_cTimeseries << ",carrying,blocked_s";
      if (m_bCategorise) m_cTimeseries << ",correct";
      m_cTimeseries << "\n";
   }
}

void CEndocrineLoopFunctions::PreStep() {
   UpdateRobots();
   for (size_t i = 0; i < m_vecRobots.size(); ++i) {
      SRobot& r = m_vecRobots[i];
      SItemSense& s = r.Controller->GetItemSense();
      s.PickedUp = false;
      s.Delivered = false;
      if (s.Holding) {
         if (InNest(r.x, r.y)) {   /* deposited the moment the robot is on the nest floor */
            SItem& sItem = m_vecItems[s.HeldIdx];
            ++m_vecDeliveredPerArea[sItem.Area];
            if (m_bRespawn) PlaceItem(sItem);
            else sItem.State = 2;
            s.Holding = false;
            s.HeldIdx = -1;
            s.Delivered = true;
            ++m_nDelivered;
         }
      }
      else if (r.Controller->WantsItem()) {
         /* pick up the nearest free item under the robot's front (within radius + pick_range) */
         double fBest = m_fRadius + m_fPick;
         int nBest = -1;
         for (size_t k = 0; k < m_vecItems.size(); ++k) {
            if (m_vecItems[k].State != 0) continue;
            double d = std::hypot(m_vecItems[k].x - r.x, m_vecItems[k].y - r.y);
            if (d <= fBest) { fBest = d; nBest = static_cast<int>(k); }
         }
         if (nBest >= 0) {
            m_vecItems[nBest].State = 1;
            s.Holding = true;
            s.HeldIdx = nBest;
            s.PickedUp = true;
            ++m_nPicked;
         }
      }
      /* the item camera: the nearest free item within camera_range (the arenas are convex or
       * open, so walls never hide an item; other robots are not taken to hide one either) */
      s.Visible = false;
      if (!s.Holding) {
         double fBest = m_fCamera;
         int nBest = -1;
         for (size_t k = 0; k < m_vecItems.size(); ++k) {
            if (m_vecItems[k].State != 0) continue;
            double d = std::hypot(m_vecItems[k].x - r.x, m_vecItems[k].y - r.y);
            if (d <= fBest) { fBest = d; nBest = static_cast<int>(k); }
         }
         if (nBest >= 0) {
            s.Visible = true;
            s.Distance = fBest;
            s.Bearing = endocrine_argos::WrapAngle(
               std::atan2(m_vecItems[nBest].y - r.y, m_vecItems[nBest].x - r.x) - r.yaw);
         }
      }
   }
}

void CEndocrineLoopFunctions::PostStep() {
   UpdateRobots();
   for (size_t i = 0; i < m_vecRobots.size(); ++i) {
      SRobot& r = m_vecRobots[i];
      const CEndocrineFootBot& c = *r.Controller;
      double fL = c.LeftSpeed(), fR = c.RightSpeed();
      double fForward = 0.5 * (fL + fR);   /* cm/s */
      /* energy of what was commanded this tick: forward if it moves forward at all, turning if
       * it turns in place, stationary otherwise; +carrying */
      double e = fForward > 1e-9 ? m_fEForward : ((fL != 0.0 || fR != 0.0) ? m_fETurning : m_fEStill);
      if (c.GetItemSense().Holding) e += m_fECarry;
      r.Energy += e * m_fDt;
      int nState = c.StateIndex();
      if (nState >= 0 && nState < m_nStates) r.StateTicks[nState] += 1.0;
      if (c.Avoiding()) ++r.AvoidingTicks;
      if (c.Contact()) ++r.ContactTicks;
      /* blocked: last tick's command drove forward, but the robot moved < 1/4 of that */
      if (r.HavePrev && r.PrevForward > 0.5) {
         double fMoved = std::hypot(r.x - r.PrevX, r.y - r.PrevY);
         if (fMoved < 0.25 * r.PrevForward / 100.0 * m_fDt) ++r.BlockedTicks;
      }
      r.PrevX = r.x;
      r.PrevY = r.y;
      r.PrevForward = fForward;
      r.HavePrev = true;
   }
   if (m_bCategorise) m_fCorrectSum += CorrectShare();
   ++m_nTicks;
   if (m_nTicks % m_nSampleEvery == 0 || IsExperimentFinished()) WriteSample(m_nTicks);
}

void CEndocrineLoopFunctions::WriteSample(long n_tick) {
   if (m_cTimeseries.is_open()) {
      double fEnergy = 0, fBlocked = 0;
      long nCarrying = 0;
      std::vector<int> vecN(m_nStates, 0);
      for (size_t i = 0; i < m_vecRobots.size(); ++i) {
         fEnergy += m_vecRobots[i].Energy;
         fBlocked += m_vecRobots[i].BlockedTicks * m_fDt;
         nCarrying += m_vecRobots[i].Controller->GetItemSense().Holding ? 1 : 0;
         int s = m_vecRobots[i].Controller->StateIndex();
         if (s >= 0 && s < m_nStates) ++vecN[s];
      }
      m_cTimeseries << n_tick << "," << m_nDelivered << "," << m_nPicked << "," << fEnergy;
      for (int s = 0; s < m_nStates; ++s) m_cTimeseries << "," << vecN[s];
      m_cTimeseries << "," << nCarrying << "," << fBlocked;
      if (m_bCategorise) m_cTimeseries << "," << CorrectShare();
      m_cTimeseries << "\n";
   }
   if (m_cPositions.is_open()) {
      for (size_t i = 0; i < m_vecRobots.size(); ++i) {
         const SRobot& r = m_vecRobots[i];
         int s = r.Controller->StateIndex();
         m_cPositions << n_tick << ",robot," << r.Controller->GetId() << "," << r.x << "," << r.y << ","
                      << ((s >= 0 && s < m_nStates) ? m_vecStateNames[s] : std::string("?")) << ","
                      << (r.Controller->GetItemSense().Holding ? 1 : 0) << "," << r.yaw << ","
                      << r.Controller->LeftSpeed() << "," << r.Controller->RightSpeed() << "\n";
      }
      for (size_t k = 0; k < m_vecItems.size(); ++k)
         if (m_vecItems[k].State == 0)
            m_cPositions << n_tick << ",item," << k << "," << m_vecItems[k].x << "," << m_vecItems[k].y << ",,,,,\n";
   }
}

/* Chapter 5: the share of robots working in, or heading for, the area their wheels suit */
double CEndocrineLoopFunctions::CorrectShare() const {
   if (m_vecRobots.empty()) return 0.0;
   long n = 0;
   for (size_t i = 0; i < m_vecRobots.size(); ++i) {
      int s = m_vecRobots[i].Controller->SuitedArea();
      if (s >= 0 && m_vecRobots[i].Controller->TargetArea() == s) ++n;
   }
   return static_cast<double>(n) / static_cast<double>(m_vecRobots.size());
}

bool CEndocrineLoopFunctions::IsExperimentFinished() {
   if (!m_bStopAll || m_bRespawn) return false;
   return m_nDelivered >= static_cast<long>(m_vecItems.size());
}

void CEndocrineLoopFunctions::PostExperiment() {
   if (m_bWritten) return;
   m_bWritten = true;
   if (m_strSummary.empty()) return;
   /* one row per run; the header is written when the file is new (or empty) */
   bool bNew = true;
   {
      std::ifstream cIn(m_strSummary.c_str());
      bNew = !cIn.good() || cIn.peek() == std::ifstream::traits_type::eof();
   }
   std::ofstream c(m_strSummary.c_str(), std::ios_base::app | std::ios_base::out);
   if (!c) { LOGERR << "cannot write " << m_strSummary << std::endl; return; }
   double fEnergy = 0, fBlocked = 0, fAvoiding = 0, fContact = 0;
   long nCarrying = 0;
   std::vector<double> vecT(m_nStates, 0.0);
   for (size_t i = 0; i < m_vecRobots.size(); ++i) {
      fEnergy += m_vecRobots[i].Energy;
      fBlocked += m_vecRobots[i].BlockedTicks * m_fDt;
      fAvoiding += m_vecRobots[i].AvoidingTicks * m_fDt;
      fContact += m_vecRobots[i].ContactTicks * m_fDt;
      nCarrying += m_vecRobots[i].Controller->GetItemSense().Holding ? 1 : 0;
      for (int s = 0; s < m_nStates; ++s) vecT[s] += m_vecRobots[i].StateTicks[s] * m_fDt;
   }
   double fAll = m_fItemValue * static_cast<double>(m_vecItems.size());
   double fEff = fAll > 0 ? (m_fItemValue * m_nDelivered - fEnergy) / fAll : 0.0;   /* Eq. 4.6 */
   if (bNew) {
      c << "label,seed,robots,ticks,seconds,items,delivered,picked,carrying_at_end,energy_consumed,energy_delivered,efficiency,blocked_s,avoiding_s,contact_s";
      for (int s = 0; s < m_nStates; ++s) c << ",time_" << m_vecStateNames[s] << "_s";
      if (m_vecAreas.size() > 1)
         for (size_t k = 0; k < m_vecAreas.size(); ++k) c << ",delivered_area" << k;
      if (m_bCategorise) c << ",correct_at_end,correct_mean";
      c << "\n";
   }
   c << m_strLabel << "," << CSimulator::GetInstance().GetRandomSeed() << "," << m_vecRobots.size() << ","
     << m_nTicks << "," << m_nTicks * m_fDt << "," << m_vecItems.size() << "," << m_nDelivered << ","
     << m_nPicked << "," << nCarrying << "," << fEnergy << "," << m_fItemValue * m_nDelivered << ","
     << fEff << "," << fBlocked << "," << fAvoiding << "," << fContact;
   for (int s = 0; s < m_nStates; ++s) c << "," << vecT[s];
   if (m_vecAreas.size() > 1)
      for (size_t k = 0; k < m_vecAreas.size(); ++k) c << "," << m_vecDeliveredPerArea[k];
   if (m_bCategorise) c << "," << CorrectShare() << "," << (m_nTicks > 0 ? m_fCorrectSum / m_nTicks : 0.0);
   c << "\n";
   LOG << "endocrine_foraging: " << m_strLabel << ": " << m_nDelivered
       << (m_bRespawn ? " items delivered (respawned; " : " of ") << m_vecItems.size()
       << (m_bRespawn ? " in the arena)" : " items delivered") << " in " << m_nTicks << " ticks, efficiency "
       << fEff << ", blocked " << fBlocked << " robot-s" << std::endl;
}

REGISTER_LOOP_FUNCTIONS(CEndocrineLoopFunctions, "endocrine_foraging")
