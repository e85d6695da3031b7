# Generated in the service issue: nerfvins/v1/*.proto -> NerfVins::proto
