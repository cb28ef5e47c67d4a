/*
 * Loop functions for the endocrine foraging experiments in ARGoS (Chapter 4 octagon, Chapter 5
 * two areas): they place the items, play each robot's item camera, pick items up and drop them
 * in the nest, count deliveries and energy (thesis Eq. 4.6), and write CSV files.
 *
 *   <loop_functions library="build/libendocrine_argos" label="endocrine_foraging">
 *     <foraging arena="octagon" apothem="4" nest="-4,2,4,4"
 *               area0_rect="-4,-4,4,2" area0_items="100"
 *               item_value="2000" camera_range="2" pick_range="0.05" respawn="false"
 *               energy_forward="8" energy_turning="4" energy_stationary="1" energy_carrying="2"
 *               stop_when_all_delivered="true" sample_every="100" label="run"
 *               summary="results/summary.csv" timeseries="results/ts.csv" positions="results/pos.csv" />
 *   </loop_functions>
 *
 * arena: "octagon" (regular, centred at the origin, flat sides facing the axes, `apothem` m
 * from the centre to each wall) or "rect" (items only inside area rectangles). The nest is the
 * rectangle `nest` (xmin,ymin,xmax,ymax) inside the arena; its floor is grey 0.5. Up to 8 item
 * areas areaK_rect / areaK_items / areaK_grey (floor grey level, default white 1.0; areas
 * overlapping the nest lose to it).
 */
#ifndef ENDOCRINE_LOOP_FUNCTIONS_H
#define ENDOCRINE_LOOP_FUNCTIONS_H

#include <argos3/core/simulator/loop_functions.h>
#include <argos3/core/utility/math/rng.h>

#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "endocrine_footbot.h"

class CEndocrineLoopFunctions : public argos::CLoopFunctions {
public:
   virtual void Init(argos::TConfigurationNode& t_tree);
   virtual void Reset();
   virtual void Destroy();
   virtual void PreStep();
   virtual void PostStep();
   virtual bool IsExperimentFinished();
   virtual void PostExperiment();
   virtual argos::CColor GetFloorColor(const argos::CVector2& c_position_on_plane);

private:
   struct SRect { double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
      bool Contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; } };
   struct SArea { SRect Rect; int Items = 0; double Grey = 1.0; };
   struct SItem { double x = 0, y = 0; int Area = 0; int State = 0; /* 0 free, 1 carried, 2 delivered */ };
   struct SRobot {
      CEndocrineFootBot* Controller = nullptr;
      double x = 0, y = 0, yaw = 0;
      double PrevX = 0, PrevY = 0, PrevForward = 0;
      bool HavePrev = false;
      std::vector<double> StateTicks;
      long BlockedTicks = 0;
      long AvoidingTicks = 0, ContactTicks = 0;
      double Energy = 0;
   };

   bool InArena(double x, double y, double f_margin) const;
   bool InNest(double x, double y) const { return m_sNest.Contains(x, y) && InArena(x, y, 0.0); }
   void PlaceItem(SItem& s_item);
   void UpdateRobots();
   void WriteSample(long n_tick);
   void OpenOutputs();
   SRect ParseRect(const std::string& str) const;

   std::string m_strArena = "octagon";
   double m_fApothem = 4.0;
   SRect m_sNest;
   std::vector<SArea> m_vecAreas;
   std::vector<SItem> m_vecItems;
   std::vector<SRobot> m_vecRobots;          /* in the order of the foot-bot map (by id) */
   double m_fItemValue = 2000.0, m_fCamera = 2.0, m_fPick = 0.05, m_fRadius = 0.085;
   double m_fEForward = 8.0, m_fETurning = 4.0, m_fEStill = 1.0, m_fECarry = 2.0;
   bool m_bRespawn = false, m_bStopAll = true;
   long m_nSampleEvery = 100;
   long m_nTicks = 0;
   long m_nDelivered = 0, m_nPicked = 0;
   std::vector<long> m_vecDeliveredPerArea;
   bool m_bCategorise = false;     /* some robot has a suited area: report the share correct */
   double m_fCorrectSum = 0.0;     /* sum over ticks of the share of robots correctly categorised */
   double CorrectShare() const;
   double m_fDt = 0.1;
   std::string m_strLabel = "run";
   std::string m_strSummary, m_strTimeseries, m_strPositions;
   std::ofstream m_cTimeseries, m_cPositions;
   int m_nStates = 0;
   std::vector<std::string> m_vecStateNames;
   argos::CRandom::CRNG* m_pcRNG = nullptr;
   bool m_bWritten = false;
};

#endif
