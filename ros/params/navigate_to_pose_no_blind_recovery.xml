<!--
  cone-mission: bt_navigator's navigate-to-pose tree (default_nav_to_pose_bt_xml, Nav2 Jazzy,
  BehaviorTree.CPP 4). It replans at 1 Hz and follows the path; when planning or following fails
  it clears the costmap concerned and tries again, and after that both costmaps, at most twice.
  It never spins, backs up, drives on a heading or waits on its own: those motions know nothing
  of the cones' rules, so the mission tree owns them (rule-aware recoveries through the
  behavior server) and the robot behaves as the simulator does. A goal that still fails ends
  ABORTED, and the mission tree decides what to do.
-->
<root BTCPP_format="4" main_tree_to_execute="NavigateToPoseNoBlindRecovery">
  <BehaviorTree ID="NavigateToPoseNoBlindRecovery">
    <RecoveryNode number_of_retries="2" name="NavigateAndClear">
      <PipelineSequence name="ReplanAndFollow">
        <RateController hz="1.0">
          <RecoveryNode number_of_retries="1" name="PlanOrClearGlobal">
            <ComputePathToPose goal="{goal}" path="{path}" planner_id="GridBased"
                               error_code_id="{compute_path_error_code}"/>
            <ClearEntireCostmap name="ClearGlobalCostmapAfterPlanning"
                                service_name="global_costmap/clear_entirely_global_costmap"/>
          </RecoveryNode>
        </RateController>
        <RecoveryNode number_of_retries="1" name="FollowOrClearLocal">
          <FollowPath path="{path}" controller_id="FollowPath"
                      error_code_id="{follow_path_error_code}"/>
          <ClearEntireCostmap name="ClearLocalCostmapAfterFollowing"
                              service_name="local_costmap/clear_entirely_local_costmap"/>
        </RecoveryNode>
      </PipelineSequence>
      <Sequence name="ClearBothCostmaps">
        <ClearEntireCostmap name="ClearLocalCostmap"
                            service_name="local_costmap/clear_entirely_local_costmap"/>
        <ClearEntireCostmap name="ClearGlobalCostmap"
                            service_name="global_costmap/clear_entirely_global_costmap"/>
      </Sequence>
    </RecoveryNode>
  </BehaviorTree>
</root>
